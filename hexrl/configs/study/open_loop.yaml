# The paper's open-loop study (§4.1): PPO and MAP-Elites, each searched over the paper's
# hyper-parameter space for a short horizon, the best configs by median run again on fresh
# seeds for a long one; random search as a control (the paper runs none: hexrl adds it).
# Run:  hexrl study configs/study/open_loop.yaml budget=laptop   (--dry-run prints the plan)
name: open_loop
controller: open_loop
seed: 0
budget: smoke
algorithms:
  map_elites:
    config: ../map_elites/open_loop.yaml     # the paper's selected settings
    label: MAP-Elites
    metrics: {paper: train/best_distance, evaluated: eval/distance}
    search:
      algorithm.mutation_rate: {kind: uniform, low: 0.0, high: 0.5}
      # The 8 open-loop nets the lab's PPO graphs name (hexapod-facts §4): 64-130
      # parameters, the paper's range; the paper gives the count, not the list.
      algorithm.hidden:
        kind: choice
        values: [[2, 2], [2, 3], [2, 4], [3, 3], [3, 4], [4, 4], [5, 4], [6, 4]]
      algorithm.bins: {kind: choice, values: [4, 5]}
  ppo:
    config: ../ppo/open_loop.yaml
    label: PPO
    metrics: {paper: train/distance_mean, evaluated: eval/distance}
    search:
      algorithm.learning_rate: {kind: log_uniform, low: 5.0e-5, high: 1.0e-2}
      algorithm.clip_epsilon: {kind: log_uniform, low: 0.05, high: 0.4}
      algorithm.entropy_coeff: {kind: log_uniform, low: 1.0e-4, high: 1.0e-2, zero_probability: 0.75}
      # The paper's text samples the "mini-batch size" from [2, 32] Ki and its table keeps 32
      # minibatches of a 32 Ki batch; hexrl samples the batch (32 minibatches each) and gives
      # each env 512 steps of it, so every batch holds whole episodes of every env.
      algorithm.frames_per_batch: {kind: int_uniform, low: 2, high: 32, unit: 1024, steps_per_env: 512}
      algorithm.hidden:
        kind: choice
        values: [[2, 2], [2, 3], [2, 4], [3, 3], [3, 4], [4, 4], [5, 4], [6, 4]]
  random_search:
    config: ../random_search/open_loop.yaml  # a control: the paper has no random search
    label: random search
    metrics: {paper: train/best_distance, evaluated: eval/distance}
claims:
  - kind: greater
    text: "Open loop, MAP-Elites walks further than PPO (§4.1: medians of 3 vs 1.5 m)"
    a: map_elites
    b: ppo
    paper_frames: 255_000_000
    paper_a: 3.0
    paper_b: 1.5
    paper_p: 0.00014
    paper_n: 20
  - kind: first_above
    text: "The best-fit individual after the first generation performs above 1.5 m (§4.1)"
    a: map_elites
    threshold: 1.5
    note: >-
      The verdict is about hexrl's settings, which the paper does not state: genes mapped to
      [-5, 5], a random start of 2 x 200 genomes, and a first log that holds that random start
      alone, before any mutation.
  - kind: narrower
    text: "MAP-Elites is more robust across seeds (abstract; Discussion)"
    a: map_elites
    b: ppo
    paper_frames: 255_000_000
  - kind: improves_longer
    text: "MAP-Elites tends to increase the performance over longer horizons than PPO (§4.1)"
    a: map_elites
    b: ppo
    paper_frames: 255_000_000
  - kind: fewer_drops
    text: "PPO was subject to oscillations and drops during the training; MAP-Elites' best never drops (Discussion)"
    a: map_elites
    b: ppo
    threshold: 0.2               # hexrl's definition of a drop: a fall of more than 0.2 m between logs
  - kind: narrower_configs
    text: "MAP-Elites is more robust across hyper-parameters (abstract; Discussion)"
    a: map_elites
    b: ppo
    paper_frames: 75_000_000
  - kind: increases_with
    text: "PPO is less robust especially for small batch sizes (Discussion)"
    a: ppo
    param: algorithm.frames_per_batch
    paper_frames: 75_000_000
  - kind: tips_over_more
    text: "Open-loop PPO's gaits quite often flip the hexapod over and walk upside-down, the \"tip-over\" gait (§4.1; Discussion)"
    a: ppo
    b: map_elites
    paper_frames: 255_000_000
  - kind: all_below
    text: "None of the PPO configs on the long horizon was statistically competitive against MAP-Elites (Discussion)"
    a: map_elites
    b: ppo
    paper_frames: 255_000_000
budgets:
  smoke:
    note: >-
      The whole pipeline at a test's size: populations of 20, PPO batches of 2 Ki frames with
      2 epochs of 4 minibatches,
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
            algorithm.num_minibatches=4]
  laptop:
    note: >-
      About an hour on 2 cores: the paper's selected configs (its Table 1) with 10 seeds each
      at 3 M frames per run (the paper: 20 seeds at 255 M, after a search over 370 PPO and
      220 MAP-Elites configs at 75 M, which does not fit here). PPO runs whole batches of
      32 Ki frames up to the horizon (2,981,888 frames), the others whole generations of 200.
    final: {frames: 2_997_000, select: base, replications: 10}
    log_every: 333_000            # 5 generations of 200
    checkpoint_every: 999_000
  laptop_search:
    note: >-
      The paper's two phases at laptop size: 16 sampled PPO configs and 8 MAP-Elites configs
      (random search: its one config) x 2 seeds at 333 k frames (MAP-Elites: its random start
      and 3 generations), then the best 3 configs of each by the search's median on 10 fresh
      seeds at 799 k frames (its random start and 10 generations) (the paper: 370 PPO and 220
      MAP-Elites configs at 75 M, then the best 4 x 20 seeds at 255 M). The report compares
      the first of the 3 (the search's best, chosen on runs the comparison does not use) and
      tests every PPO finalist against MAP-Elites; docs/study.md says why it does not report
      the best on the long horizon, as the paper does. The study first ran with 1 finalist
      each (2.5 hours) and was then continued with 3 (the same command).
    search:
      frames: 333_000
      configs: {map_elites: 8, ppo: 16, random_search: 1}
      replications: {map_elites: 2, ppo: 2, random_search: 2}
    final: {frames: 799_200, select: best, top: 3, replications: 10}
    log_every: 133_200            # 2 generations of 200 (the random start), then every 2
    checkpoint_every: 399_600
  paper:
    note: >-
      The paper's counts (§4.1): about 2,500 hours of this 2-core machine by the dry run.
    search:
      frames: 75_000_000
      configs: {map_elites: 220, ppo: 370, random_search: 1}
      replications: {map_elites: 3, ppo: 4, random_search: 3}
    final: {frames: 255_000_000, select: best, top: 4, replications: 20}
    log_every: 4_995_000          # 75 generations of 200
    checkpoint_every: 10_000_000
