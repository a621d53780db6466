"""Which process steps which environment groups: the learner's own and each rollout worker's.

Both trainers use it: environments are batched in groups (one terrain, one MjModel each), group k
seeded by its index, so the environments are the same whichever process steps them.
"""

from __future__ import annotations

from cmr_deploy.core.errors import CmrError

Plan = list[tuple[int, int]]  # one process's environment groups: (group index, environments)


def layout(cfg) -> tuple[list[Plan], Plan]:
    """Which process steps which environment groups: (one plan per rollout worker, the learner's own).
    The learner's cfg.learner_envs come first (groups 0, 1, ...: on flat ground by default, see
    `group_terrains`), then the other environments split evenly over cfg.workers; each process's
    into groups of at most cfg.group. Group k is seeded by its index."""
    check_layout(cfg)
    plans, k = [], 0
    sizes = split_even(cfg.envs - cfg.learner_envs, cfg.workers) if cfg.workers else []
    for n in [cfg.learner_envs, *sizes]:
        groups = group_sizes(n, cfg.group) if n else []
        plans.append([(k + j, g) for j, g in enumerate(groups)])
        k += len(groups)
    return plans[1:], plans[0]


def group_terrains(cfg) -> list[str]:
    """The terrain of each environment group of `layout`, each terrain on an equal share of the
    environments: in index order, the learner's groups go to the first terrain with room left in its
    share (flat by default: the cheapest physics beside the updates), the workers' to the terrain
    furthest below its share (ties to the earlier one), so a worker's groups interleave the terrains
    and the workers' loads stay even."""
    workers, mine = layout(cfg)
    room = [cfg.envs / len(cfg.terrains)] * len(cfg.terrains)  # environments left in each terrain's share
    out = []
    for plan, learner in [(mine, True), *[(p, False) for p in workers]]:
        for _, n in plan:
            if learner:
                t = next((i for i, r in enumerate(room) if r > 0), 0)
            else:
                t = max(range(len(room)), key=lambda i: (room[i], -i))
            room[t] -= n
            out.append(cfg.terrains[t])
    return out


def check_layout(cfg) -> None:
    """Environments, workers and the learner's own environments fit together (one-line errors)."""
    if not 0 <= cfg.learner_envs <= cfg.envs:
        raise CmrError(f"--learner-envs must be in [0, {cfg.envs}] (--envs), found {cfg.learner_envs}")
    if cfg.workers < 0:
        raise CmrError(f"--workers must be >= 0, found {cfg.workers}")
    rest = cfg.envs - cfg.learner_envs
    if cfg.workers == 0 and rest:
        raise CmrError(f"--workers 0 needs --learner-envs = --envs ({cfg.envs}), found {cfg.learner_envs}")
    if cfg.workers > rest:
        raise CmrError(f"--envs - --learner-envs must be >= --workers, found {rest} < {cfg.workers}")


def proportional(total: int, weights: list[int]) -> list[int]:
    """`total` split in proportion to `weights`, summing to `total` (largest remainders first)."""
    exact = [total * w / sum(weights) for w in weights]
    out = [int(x) for x in exact]
    for k in sorted(range(len(out)), key=lambda k: out[k] - exact[k])[: total - sum(out)]:
        out[k] += 1
    return out


def split_even(n: int, parts: int) -> list[int]:
    """n as `parts` counts differing by at most one (the first ones larger)."""
    return [n // parts + (1 if i < n % parts else 0) for i in range(parts)]


def group_sizes(n_envs: int, group: int) -> list[int]:
    """Split a worker's environments into batches of at most `group` (one terrain each)."""
    return split_even(n_envs, -(-n_envs // max(group, 1)))
