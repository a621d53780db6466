# Sourced by pilots_v4.sh and pilots_v5.sh: the 12-DOF CMR pilots' stage options (fair12-v3's stage 6 without
# its noise option) and `run NAME INIT ALPHA [options...]`, 1000 iterations on seed 6 from INIT with noise
# U(0, ALPHA), to checkpoints/stages/pilot_NAME_cmr.{pt,onnx}, its log train12_pilot_NAME_cmr.log here.
T=checkpoints/stages/urg_teacher_g1_12dof.onnx
common=(--beta-zero 0 --max-difficulty 0.7 --renew-terrain 125 --perturb push_mps=0.5 --perturb push_interval_s=3
  --terrain flat --terrain uneven --terrain uneven --terrain uneven --lr 1e-4)
run() {
  local name=$1 init=$2 alpha=$3
  shift 3
  cmr-train --method cmr --teacher $T --recipe fair12-pilot --seed 6 --gp-weight 3e-8 --envs 64 --steps 8 \
    --updates 4 --batch 512 --keep-up --iterations 1000 --init "$init" --alpha-proprio "$alpha" "${common[@]}" "$@" \
    --out "checkpoints/stages/pilot_${name}_cmr.pt" --resume 2> "experiments/pilots_12dof/train12_pilot_${name}_cmr.log"
  cmr-export "checkpoints/stages/pilot_${name}_cmr.pt" -o "checkpoints/stages/pilot_${name}_cmr.onnx"
}
