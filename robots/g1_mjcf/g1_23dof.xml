<!--
  g1_23dof, the G1 of mode_machine 4, 10: written by tools/maintain/write_variants.py from g1_29dof.xml, never edited by hand.
  Welded at 0 rad (the joint removed, its child body fixed to its parent, its actuator gone): waist_roll_joint, waist_pitch_joint, left_wrist_pitch_joint, left_wrist_yaw_joint, right_wrist_pitch_joint, right_wrist_yaw_joint.
  As the vendor's files differ from its 29-DOF: the joints are not there; bodies, masses and inertias are the 29-DOF model's.
-->
<mujoco model="g1_23dof">
  <compiler angle="radian"/>

  <option timestep="0.005" integrator="implicitfast"/>

  <default>
    <default class="g1">
      <geom contype="0" friction="1 0.01 0.001" density="0"/>
      <site size="0.01 0.005 0.005" group="5" rgba="1 0 0 1"/>
      <general input="pos" biastype="affine" biasprm="0 -1"/>
      <default class="motor_7520_14">
        <joint actuatorfrcrange="-88 88" armature="0.0101775"/>
        <general forcerange="-88 88" gainprm="40.1792" biasprm="0 -40.1792 -2.55789"/>
      </default>
      <default class="motor_7520_22">
        <joint actuatorfrcrange="-139 139" armature="0.0251019"/>
        <general forcerange="-139 139" gainprm="99.0984" biasprm="0 -99.0984 -6.3088"/>
      </default>
      <default class="motor_5020x2">
        <joint actuatorfrcrange="-50 50" armature="0.00721945"/>
        <general forcerange="-50 50" gainprm="28.5012" biasprm="0 -28.5012 -1.81445"/>
      </default>
      <default class="motor_5020">
        <joint actuatorfrcrange="-25 25" armature="0.00360973"/>
        <general forcerange="-25 25" gainprm="14.2506" biasprm="0 -14.2506 -0.907223"/>
      </default>
      <default class="motor_4010">
        <joint actuatorfrcrange="-5 5" armature="0.00425"/>
        <general forcerange="-5 5" gainprm="16.7783" biasprm="0 -16.7783 -1.06814"/>
      </default>
      <default class="link">
        <geom type="capsule" rgba="0.72 0.74 0.78 1"/>
      </default>
      <default class="trunk">
        <geom rgba="0.25 0.27 0.3 1"/>
      </default>
      <default class="foot">
        <geom type="box" priority="1" rgba="0.15 0.15 0.15 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" childclass="g1" pos="0 0 0.793">
      <inertial pos="0 0 -0.07605" quat="1 0 -0.000399148 0" mass="3.813" diaginertia="0.010549 0.0093089 0.0079184"/>
      <joint name="floating_base_joint" type="free"/>
      <geom name="pelvis_geom" class="trunk" size="0.06 0.1 0.05" pos="0 0 -0.07" type="box"/>
      <site name="imu_in_pelvis" pos="0.04525 0 -0.08339"/>
      <body name="left_hip_pitch_link" pos="0 0.064452 -0.1027">
        <inertial pos="0.002741 0.047791 -0.02606" quat="0.954862 0.293964 0.0302556 0.030122" mass="1.35" diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="left_hip_pitch_joint" class="motor_7520_14" range="-2.5307 2.8798" axis="0 1 0"/>
        <geom name="left_hip_pitch_geom" class="link" size="0.045 0.0301335" pos="0 0.026 -0.0152325" quat="0.867612 0.497242 0 0"/>
        <body name="left_hip_roll_link" pos="0 0.052 -0.030465" quat="0.996179 0 -0.0873386 0">
          <inertial pos="0.029812 -0.001045 -0.087934" quat="0.977808 -1.97119e-05 0.205576 -0.0403793" mass="1.52" diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="left_hip_roll_joint" class="motor_7520_22" range="-0.5236 2.9671" axis="1 0 0"/>
          <geom name="left_hip_roll_geom" class="link" size="0.05 0.0633064" pos="0.0125005 0 -0.06206" quat="0.995066 0 -0.0992197 0"/>
          <body name="left_hip_yaw_link" pos="0.025001 0 -0.12412">
            <inertial pos="-0.057709 -0.010981 -0.15078" quat="0.600598 0.15832 0.223482 0.751181" mass="1.702" diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="left_hip_yaw_joint" class="motor_7520_14" range="-2.7576 2.7576"/>
            <geom name="left_hip_yaw_geom" class="link" size="0.055 0.0969288" pos="-0.0391365 0.00107445 -0.08867" quat="0.978467 0.00566444 0.206326 0"/>
            <body name="left_knee_link" pos="-0.078273 0.0021489 -0.17734" quat="0.996179 0 0.0873386 0">
              <inertial pos="0.005457 0.003964 -0.12074" quat="0.923418 -0.0327699 0.0158246 0.382067" mass="1.932" diaginertia="0.0113804 0.0112778 0.00146458"/>
              <joint name="left_knee_joint" class="motor_7520_22" range="-0.087267 2.8798" axis="0 1 0"/>
              <geom name="left_knee_geom" class="link" size="0.045 0.150005" pos="0 -4.72225e-05 -0.150005" quat="1 -0.000157403 0 0"/>
              <body name="left_ankle_pitch_link" pos="0 -9.4445e-05 -0.30001">
                <inertial pos="-0.007269 0 0.011137" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074" diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="left_ankle_pitch_joint" class="motor_5020x2" range="-0.87267 0.5236" axis="0 1 0"/>
                <body name="left_ankle_roll_link" pos="0 0 -0.017558">
                  <inertial pos="0.026505 0 -0.016425" quat="-0.000481092 0.728482 -0.000618967 0.685065" mass="0.608" diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="left_ankle_roll_joint" class="motor_5020x2" range="-0.2618 0.2618" axis="1 0 0"/>
                  <geom name="left_foot" class="foot" size="0.093 0.03 0.01" pos="0.039 0 -0.025"/>
                  <site name="left_foot" pos="0.04 0 -0.037"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_hip_pitch_link" pos="0 -0.064452 -0.1027">
        <inertial pos="0.002741 -0.047791 -0.02606" quat="0.954862 -0.293964 0.0302556 -0.030122" mass="1.35" diaginertia="0.00181517 0.00153422 0.00116212"/>
        <joint name="right_hip_pitch_joint" class="motor_7520_14" range="-2.5307 2.8798" axis="0 1 0"/>
        <geom name="right_hip_pitch_geom" class="link" size="0.045 0.0301335" pos="0 -0.026 -0.0152325" quat="0.867612 -0.497242 0 0"/>
        <body name="right_hip_roll_link" pos="0 -0.052 -0.030465" quat="0.996179 0 -0.0873386 0">
          <inertial pos="0.029812 0.001045 -0.087934" quat="0.977808 1.97119e-05 0.205576 0.0403793" mass="1.52" diaginertia="0.00254986 0.00241169 0.00148755"/>
          <joint name="right_hip_roll_joint" class="motor_7520_22" range="-2.9671 0.5236" axis="1 0 0"/>
          <geom name="right_hip_roll_geom" class="link" size="0.05 0.0633064" pos="0.0125005 0 -0.06206" quat="0.995066 0 -0.0992197 0"/>
          <body name="right_hip_yaw_link" pos="0.025001 0 -0.12412">
            <inertial pos="-0.057709 0.010981 -0.15078" quat="0.751181 0.223482 0.15832 0.600598" mass="1.702" diaginertia="0.00776166 0.00717575 0.00160139"/>
            <joint name="right_hip_yaw_joint" class="motor_7520_14" range="-2.7576 2.7576"/>
            <geom name="right_hip_yaw_geom" class="link" size="0.055 0.0969288" pos="-0.0391365 -0.00107445 -0.08867" quat="0.978467 -0.00566444 0.206326 0"/>
            <body name="right_knee_link" pos="-0.078273 -0.0021489 -0.17734" quat="0.996179 0 0.0873386 0">
              <inertial pos="0.005457 -0.003964 -0.12074" quat="0.923439 0.0345276 0.0116333 -0.382012" mass="1.932" diaginertia="0.011374 0.0112843 0.00146452"/>
              <joint name="right_knee_joint" class="motor_7520_22" range="-0.087267 2.8798" axis="0 1 0"/>
              <geom name="right_knee_geom" class="link" size="0.045 0.150005" pos="0 4.72225e-05 -0.150005" quat="1 0.000157403 0 0"/>
              <body name="right_ankle_pitch_link" pos="0 9.4445e-05 -0.30001">
                <inertial pos="-0.007269 0 0.011137" quat="0.603053 0.369225 0.369225 0.603053" mass="0.074" diaginertia="1.89e-05 1.40805e-05 6.9195e-06"/>
                <joint name="right_ankle_pitch_joint" class="motor_5020x2" range="-0.87267 0.5236" axis="0 1 0"/>
                <body name="right_ankle_roll_link" pos="0 0 -0.017558">
                  <inertial pos="0.026505 0 -0.016425" quat="0.000481092 0.728482 0.000618967 0.685065" mass="0.608" diaginertia="0.00167218 0.0016161 0.000217621"/>
                  <joint name="right_ankle_roll_joint" class="motor_5020x2" range="-0.2618 0.2618" axis="1 0 0"/>
                  <geom name="right_foot" class="foot" size="0.093 0.03 0.01" pos="0.039 0 -0.025"/>
                  <site name="right_foot" pos="0.04 0 -0.037"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="waist_yaw_link">
        <inertial pos="0.003494 0.000233 0.018034" quat="0.289697 0.591001 -0.337795 0.672821" mass="0.214" diaginertia="0.000163531 0.000107714 0.000102205"/>
        <joint name="waist_yaw_joint" class="motor_7520_14" range="-2.618 2.618"/>
        <geom name="waist_yaw_geom" class="link" size="0.05 0.0220891" pos="-0.00198175 0 0.022" quat="0.0449034 0 0.998991 0"/>
        <body name="waist_roll_link" pos="-0.0039635 0 0.044">
          <inertial pos="0 2.3e-05 0" quat="0.5 0.5 -0.5 0.5" mass="0.086" diaginertia="8.245e-06 7.079e-06 6.339e-06"/>
          <body name="torso_link">
            <inertial pos="0.00203158 0.000339683 0.184568" quat="0.999803 -6.03319e-05 0.0198256 0.00131986" mass="7.818" diaginertia="0.121847 0.109825 0.0273735"/>
            <geom name="torso_geom" class="trunk" size="0.07 0.1 0.12" pos="0 0 0.18" type="box"/>
            <geom name="head_geom" class="trunk" size="0.07" pos="0 0 0.43"/>
            <site name="imu_in_torso" pos="-0.03959 -0.00224 0.14792"/>
            <body name="left_shoulder_pitch_link" pos="0.0039563 0.10022 0.24778" quat="0.990264 0.139201 1.38722e-05 -9.86868e-05">
              <inertial pos="0 0.035892 -0.011628" quat="0.654152 0.0130458 -0.326267 0.68225" mass="0.718" diaginertia="0.000465864 0.000432842 0.000406394"/>
              <joint name="left_shoulder_pitch_joint" class="motor_5020" range="-3.0892 2.6704" axis="0 1 0"/>
              <geom name="left_shoulder_pitch_geom" class="link" size="0.035 0.0202194" pos="0 0.019 -0.0069155" quat="0.819153 0.573575 0 0"/>
              <body name="left_shoulder_roll_link" pos="0 0.038 -0.013831" quat="0.990268 -0.139172 0 0">
                <inertial pos="-0.000227 0.00727 -0.063243" quat="0.701256 -0.0196223 -0.00710317 0.712604" mass="0.643" diaginertia="0.000691311 0.000618011 0.000388977"/>
                <joint name="left_shoulder_roll_joint" class="motor_5020" range="-1.5882 2.2515" axis="1 0 0"/>
                <geom name="left_shoulder_roll_geom" class="link" size="0.035 0.0516942" pos="0 0.00312 -0.0516" quat="0.999544 0.0301912 0 0"/>
                <body name="left_shoulder_yaw_link" pos="0 0.00624 -0.1032">
                  <inertial pos="0.010773 -0.002949 -0.072009" quat="0.716879 -0.0964829 -0.0679942 0.687134" mass="0.734" diaginertia="0.00106187 0.00103217 0.000400661"/>
                  <joint name="left_shoulder_yaw_joint" class="motor_5020" range="-2.618 2.618"/>
                  <geom name="left_shoulder_yaw_geom" class="link" size="0.035 0.0410251" pos="0.0078915 0 -0.040259" quat="0.99532 0 -0.096631 0"/>
                  <body name="left_elbow_link" pos="0.015783 0 -0.080518">
                    <inertial pos="0.064956 0.004454 -0.010062" quat="0.541765 0.636132 0.388821 0.388129" mass="0.6" diaginertia="0.000443035 0.000421612 0.000259353"/>
                    <joint name="left_elbow_joint" class="motor_5020" range="-1.0472 2.0944" axis="0 1 0"/>
                    <geom name="left_elbow_geom" class="link" size="0.03 0.0502582" pos="0.05 0.000943955 -0.005" quat="0.741447 0.0126658 -0.670892 0"/>
                    <body name="left_wrist_roll_link" pos="0.1 0.00188791 -0.01">
                      <inertial pos="0.0171394 0.000537591 4.8864e-07" quat="0.575338 0.411667 -0.574906 0.411094" mass="0.085445" diaginertia="5.48211e-05 4.96646e-05 3.57798e-05"/>
                      <joint name="left_wrist_roll_joint" class="motor_5020" range="-1.97222 1.97222" axis="1 0 0"/>
                      <geom name="left_wrist_roll_geom" class="link" size="0.03 0.019" pos="0.019 0 0" quat="0.707107 0 -0.707107 0"/>
                      <body name="left_wrist_pitch_link" pos="0.038 0 0">
                        <inertial pos="0.0229999 -0.00111685 -0.00111658" quat="0.249998 0.661363 0.293036 0.643608" mass="0.48405" diaginertia="0.000430353 0.000429873 0.000164648"/>
                        <geom name="left_wrist_pitch_geom" class="link" size="0.03 0.023" pos="0.023 0 0" quat="0.707107 0 -0.707107 0"/>
                        <body name="left_wrist_yaw_link" pos="0.046 0 0">
                          <inertial pos="0.0708244 0.000191745 0.00161742" quat="0.510571 0.526295 0.468078 0.493188" mass="0.254576" diaginertia="0.000646113 0.000559993 0.000147566"/>
                          <geom name="left_hand" class="link" size="0.03 0.0707107" pos="0.07 -0.01 0" quat="0.707107 -0.1 -0.7 0"/>
                          <site name="left_palm" pos="0.08 0 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
            <body name="right_shoulder_pitch_link" pos="0.0039563 -0.10021 0.24778" quat="0.990264 -0.139201 1.38722e-05 9.86868e-05">
              <inertial pos="0 -0.035892 -0.011628" quat="0.68225 -0.326267 0.0130458 0.654152" mass="0.718" diaginertia="0.000465864 0.000432842 0.000406394"/>
              <joint name="right_shoulder_pitch_joint" class="motor_5020" range="-3.0892 2.6704" axis="0 1 0"/>
              <geom name="right_shoulder_pitch_geom" class="link" size="0.035 0.0202194" pos="0 -0.019 -0.0069155" quat="0.819153 -0.573575 0 0"/>
              <body name="right_shoulder_roll_link" pos="0 -0.038 -0.013831" quat="0.990268 0.139172 0 0">
                <inertial pos="-0.000227 -0.00727 -0.063243" quat="0.712604 -0.00710317 -0.0196223 0.701256" mass="0.643" diaginertia="0.000691311 0.000618011 0.000388977"/>
                <joint name="right_shoulder_roll_joint" class="motor_5020" range="-2.2515 1.5882" axis="1 0 0"/>
                <geom name="right_shoulder_roll_geom" class="link" size="0.035 0.0516942" pos="0 -0.00312 -0.0516" quat="0.999544 -0.0301912 0 0"/>
                <body name="right_shoulder_yaw_link" pos="0 -0.00624 -0.1032">
                  <inertial pos="0.010773 0.002949 -0.072009" quat="0.687134 -0.0679942 -0.0964829 0.716879" mass="0.734" diaginertia="0.00106187 0.00103217 0.000400661"/>
                  <joint name="right_shoulder_yaw_joint" class="motor_5020" range="-2.618 2.618"/>
                  <geom name="right_shoulder_yaw_geom" class="link" size="0.035 0.0410251" pos="0.0078915 0 -0.040259" quat="0.99532 0 -0.096631 0"/>
                  <body name="right_elbow_link" pos="0.015783 0 -0.080518">
                    <inertial pos="0.064956 -0.004454 -0.010062" quat="0.388129 0.388821 0.636132 0.541765" mass="0.6" diaginertia="0.000443035 0.000421612 0.000259353"/>
                    <joint name="right_elbow_joint" class="motor_5020" range="-1.0472 2.0944" axis="0 1 0"/>
                    <geom name="right_elbow_geom" class="link" size="0.03 0.0502582" pos="0.05 -0.000943955 -0.005" quat="0.741447 -0.0126658 -0.670892 0"/>
                    <body name="right_wrist_roll_link" pos="0.1 -0.00188791 -0.01">
                      <inertial pos="0.0171394 -0.000537591 4.8864e-07" quat="0.411667 0.575338 -0.411094 0.574906" mass="0.085445" diaginertia="5.48211e-05 4.96646e-05 3.57798e-05"/>
                      <joint name="right_wrist_roll_joint" class="motor_5020" range="-1.97222 1.97222" axis="1 0 0"/>
                      <geom name="right_wrist_roll_geom" class="link" size="0.03 0.019" pos="0.019 0 0" quat="0.707107 0 -0.707107 0"/>
                      <body name="right_wrist_pitch_link" pos="0.038 0 0">
                        <inertial pos="0.0229999 0.00111685 -0.00111658" quat="0.643608 0.293036 0.661363 0.249998" mass="0.48405" diaginertia="0.000430353 0.000429873 0.000164648"/>
                        <geom name="right_wrist_pitch_geom" class="link" size="0.03 0.023" pos="0.023 0 0" quat="0.707107 0 -0.707107 0"/>
                        <body name="right_wrist_yaw_link" pos="0.046 0 0">
                          <inertial pos="0.0708244 -0.000191745 0.00161742" quat="0.493188 0.468078 0.526295 0.510571" mass="0.254576" diaginertia="0.000646113 0.000559993 0.000147566"/>
                          <geom name="right_hand" class="link" size="0.03 0.0707107" pos="0.07 0.01 0" quat="0.707107 0.1 -0.7 0"/>
                          <site name="right_palm" pos="0.08 0 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="left_hip_pitch" class="motor_7520_14" joint="left_hip_pitch_joint"/>
    <general name="left_hip_roll" class="motor_7520_22" joint="left_hip_roll_joint"/>
    <general name="left_hip_yaw" class="motor_7520_14" joint="left_hip_yaw_joint"/>
    <general name="left_knee" class="motor_7520_22" joint="left_knee_joint"/>
    <general name="left_ankle_pitch" class="motor_5020x2" joint="left_ankle_pitch_joint"/>
    <general name="left_ankle_roll" class="motor_5020x2" joint="left_ankle_roll_joint"/>
    <general name="right_hip_pitch" class="motor_7520_14" joint="right_hip_pitch_joint"/>
    <general name="right_hip_roll" class="motor_7520_22" joint="right_hip_roll_joint"/>
    <general name="right_hip_yaw" class="motor_7520_14" joint="right_hip_yaw_joint"/>
    <general name="right_knee" class="motor_7520_22" joint="right_knee_joint"/>
    <general name="right_ankle_pitch" class="motor_5020x2" joint="right_ankle_pitch_joint"/>
    <general name="right_ankle_roll" class="motor_5020x2" joint="right_ankle_roll_joint"/>
    <general name="waist_yaw" class="motor_7520_14" joint="waist_yaw_joint"/>
    <general name="left_shoulder_pitch" class="motor_5020" joint="left_shoulder_pitch_joint"/>
    <general name="left_shoulder_roll" class="motor_5020" joint="left_shoulder_roll_joint"/>
    <general name="left_shoulder_yaw" class="motor_5020" joint="left_shoulder_yaw_joint"/>
    <general name="left_elbow" class="motor_5020" joint="left_elbow_joint"/>
    <general name="left_wrist_roll" class="motor_5020" joint="left_wrist_roll_joint"/>
    <general name="right_shoulder_pitch" class="motor_5020" joint="right_shoulder_pitch_joint"/>
    <general name="right_shoulder_roll" class="motor_5020" joint="right_shoulder_roll_joint"/>
    <general name="right_shoulder_yaw" class="motor_5020" joint="right_shoulder_yaw_joint"/>
    <general name="right_elbow" class="motor_5020" joint="right_elbow_joint"/>
    <general name="right_wrist_roll" class="motor_5020" joint="right_wrist_roll_joint"/>
  </actuator>

  <sensor>
    <gyro site="imu_in_pelvis" name="imu_ang_vel"/>
    <velocimeter site="imu_in_pelvis" name="imu_lin_vel"/>
    <accelerometer site="imu_in_pelvis" name="imu_lin_acc"/>
  </sensor>
</mujoco>
