# The paper's closed-loop study (§4.2): PPO and MAP-Elites, 50 sampled configs each for a
# short horizon, the best config by median run again on fresh seeds for a long one; random
# search as a control (the paper runs none: hexrl adds it).
# Run:  hexrl study configs/study/closed_loop.yaml budget=laptop   (--dry-run prints the plan)
name: closed_loop
controller: closed_loop
seed: 0
budget: smoke
algorithms:
  map_elites:
    config: ../map_elites/closed_loop.yaml   # the paper's selected settings
    label: MAP-Elites
    metrics: {paper: train/best_distance, evaluated: eval/distance}
    search:
      algorithm.mutation_rate: {kind: uniform, low: 0.0, high: 0.5}
      # The paper's 8 closed-loop nets span 98-282 parameters ([2, 2] to [6, 6]) but are not
      # listed; these 8 are hexrl's choice, with both of the paper's selected nets in them.
      algorithm.hidden:
        kind: choice
        values: [[2, 2], [3, 3], [3, 4], [4, 4], [4, 5], [5, 5], [5, 6], [6, 6]]
      algorithm.bins: {kind: choice, values: [4, 5]}
  ppo:
    config: ../ppo/closed_loop.yaml
    label: PPO
    metrics: {paper: train/distance_mean, evaluated: eval/distance}
    search:
      algorithm.learning_rate: {kind: log_uniform, low: 5.0e-5, high: 1.0e-2}
      algorithm.clip_epsilon: {kind: log_uniform, low: 0.05, high: 0.4}
      algorithm.entropy_coeff: {kind: log_uniform, low: 1.0e-4, high: 1.0e-2, zero_probability: 0.75}
      # 16, 32 or 64 Ki frames (§4.2), 32 minibatches each, 512 steps per env.
      algorithm.frames_per_batch: {kind: choice, values: [16384, 32768, 65536], steps_per_env: 512}
      algorithm.hidden:
        kind: choice
        values: [[2, 2], [3, 3], [3, 4], [4, 4], [4, 5], [5, 5], [5, 6], [6, 6]]
  random_search:
    config: ../random_search/closed_loop.yaml  # a control: the paper has no random search
    label: random search
    metrics: {paper: train/best_distance, evaluated: eval/distance}
claims:
  - kind: greater
    text: "Closed loop, MAP-Elites ends above PPO (§4.2: medians of about 6.9 vs 6.6 m)"
    a: map_elites
    b: ppo
    paper_frames: 1_600_000_000
    paper_a: 6.9
    paper_b: 6.6
    paper_p: 0.0006
    paper_n: 20
  - kind: greater
    text: "Closed loop, MAP-Elites ends above PPO (§4.2), judged on the corrected archive"
    note: >-
      hexrl's correction (the budgets with `reevaluation`): every elite's median over the same
      seeded noisy starts; PPO's mean action over the same starts
    a: map_elites
    b: ppo
    metric: corrected
    paper_frames: 1_600_000_000
  - kind: elites_above
    text: "MAP-Elites' archives hold 3 to 25 controllers above PPO's median (§4.2, Fig. 1 right)"
    a: map_elites
    b: ppo
    paper_frames: 1_600_000_000
    low: 3
    high: 25
  - kind: narrower
    text: "MAP-Elites is more robust across seeds (abstract)"
    a: map_elites
    b: ppo
    paper_frames: 1_600_000_000
  - kind: overtakes
    text: "PPO ascends quicker; MAP-Elites needs a longer horizon to dominate (§4.2; Discussion)"
    a: map_elites
    b: ppo
    paper_frames: 1_600_000_000
  - kind: narrower_configs
    text: "After 533M frames MAP-Elites' configs vary less than PPO's (§4.2, Fig. 2 left)"
    a: map_elites
    b: ppo
    paper_frames: 533_000_000
budgets:
  smoke:
    note: >-
      The whole pipeline at a test's size: populations of 20, PPO batches of 2 Ki frames with
      2 epochs of 4 minibatches (eager: the compiled update has tests of its own),
      2 sampled configs per searched algorithm. Numbers mean nothing.
    search:
      frames: 13_320
      configs: {map_elites: 2, ppo: 2, random_search: 1}
      replications: {map_elites: 2, ppo: 2, random_search: 2}
    final: {frames: 19_980, select: best, top: 1, replications: 2}
    log_every: 13_320             # 2 generations of 20
    checkpoint_every: 10_000
    overrides:
      map_elites: [algorithm.batch_size=20, env.num_envs=20]
      random_search: [algorithm.population_size=20, env.num_envs=20]
      ppo: [algorithm.frames_per_batch=2048, env.num_envs=16, algorithm.num_epochs=2,
            algorithm.num_minibatches=4, algorithm.compile=false]
  laptop:
    note: >-
      The paper's selected configs (its Table 1) with 10 seeds each at 2 M frames per run
      (the paper: 20 seeds at 1.6 B, after 50 configs x 3 seeds at 533 M per algorithm, which
      does not fit here). The dry run's first-steps speeds put it at about 40 minutes on 2
      cores; evolved closed-loop gaits make more contacts and run slower than random ones,
      and each MAP-Elites run's re-evaluation (every elite from 8 starts) costs about as
      many frames again as its training.
    final: {frames: 1_998_000, select: base, replications: 10}
    log_every: 333_000            # 5 generations of 200
    checkpoint_every: 666_000
    reevaluation: 8               # the corrected view: each run's end from 8 seeded starts
  laptop_search:
    note: >-
      The paper's two phases at laptop size: 16 sampled PPO configs and 8 MAP-Elites configs
      (random search: its one config) x 2 seeds at 333 k frames (MAP-Elites: its random start
      and 3 generations), then the best 3 configs of each by the search's median on 10 fresh
      seeds at 799 k frames (its random start and 10 generations) (the paper: 50 configs x 3
      seeds at 533 M per algorithm, then the best x 20 seeds at 1.6 B). The report compares
      the first of the 3 (the search's best, as the paper's closed-loop rule takes it) and
      names the best of the 3 on the long horizon (the paper's open-loop rule). The study
      first ran with 1 finalist each (1.5 hours) and was then continued with 3 (the same
      command).
    search:
      frames: 333_000
      configs: {map_elites: 8, ppo: 16, random_search: 1}
      replications: {map_elites: 2, ppo: 2, random_search: 2}
    final: {frames: 799_200, select: best, top: 3, replications: 10}
    log_every: 133_200            # 2 generations of 200 (the random start), then every 2
    checkpoint_every: 399_600
  paper:
    note: >-
      The paper's counts (§4.2): about 2,800 hours of this 2-core machine by the dry run.
    search:
      frames: 533_000_000
      configs: {map_elites: 50, ppo: 50, random_search: 1}
      replications: {map_elites: 3, ppo: 3, random_search: 3}
    final: {frames: 1_598_599_800, select: best, top: 1, replications: 20}
    log_every: 19_980_000         # 300 generations of 200
    checkpoint_every: 20_000_000
    reevaluation: 8               # hexrl's choice (the Uncertain QD papers use 512)
