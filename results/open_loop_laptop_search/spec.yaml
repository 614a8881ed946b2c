name: open_loop
controller: open_loop
seed: 0
budget: laptop_search
algorithms:
  map_elites:
    config: ../map_elites/open_loop.yaml
    label: MAP-Elites
    metrics:
      paper: train/best_distance
      evaluated: eval/distance
    search:
      algorithm.mutation_rate:
        kind: uniform
        low: 0.0
        high: 0.5
        values: null
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
      algorithm.hidden:
        kind: choice
        low: null
        high: null
        values:
        - - 2
          - 2
        - - 2
          - 3
        - - 2
          - 4
        - - 3
          - 3
        - - 3
          - 4
        - - 4
          - 4
        - - 5
          - 4
        - - 6
          - 4
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
      algorithm.bins:
        kind: choice
        low: null
        high: null
        values:
        - 4
        - 5
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
  ppo:
    config: ../ppo/open_loop.yaml
    label: PPO
    metrics:
      paper: train/distance_mean
      evaluated: eval/distance
    search:
      algorithm.learning_rate:
        kind: log_uniform
        low: 5.0e-05
        high: 0.01
        values: null
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
      algorithm.clip_epsilon:
        kind: log_uniform
        low: 0.05
        high: 0.4
        values: null
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
      algorithm.entropy_coeff:
        kind: log_uniform
        low: 0.0001
        high: 0.01
        values: null
        unit: 1
        zero_probability: 0.75
        steps_per_env: null
      algorithm.frames_per_batch:
        kind: int_uniform
        low: 2.0
        high: 32.0
        values: null
        unit: 1024
        zero_probability: 0.0
        steps_per_env: 512
      algorithm.hidden:
        kind: choice
        low: null
        high: null
        values:
        - - 2
          - 2
        - - 2
          - 3
        - - 2
          - 4
        - - 3
          - 3
        - - 3
          - 4
        - - 4
          - 4
        - - 5
          - 4
        - - 6
          - 4
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
  random_search:
    config: ../random_search/open_loop.yaml
    label: random search
    metrics:
      paper: train/best_distance
      evaluated: eval/distance
    search: {}
claims:
- kind: greater
  text: "Open loop, MAP-Elites walks further than PPO (\xA74.1: medians of 3 vs 1.5\
    \ m)"
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 255000000
  paper_a: 3.0
  paper_b: 1.5
  paper_p: 0.00014
  paper_n: 20
  threshold: null
  low: null
  high: null
  param: null
- kind: first_above
  text: "The best-fit individual after the first generation performs above 1.5 m (\xA7\
    4.1)"
  note: 'The verdict is about hexrl''s settings, which the paper does not state: genes
    mapped to [-5, 5], a random start of 2 x 200 genomes, and a first log that holds
    that random start alone, before any mutation.'
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 0
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: 1.5
  low: null
  high: null
  param: null
- kind: narrower
  text: MAP-Elites is more robust across seeds (abstract; Discussion)
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 255000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: improves_longer
  text: "MAP-Elites tends to increase the performance over longer horizons than PPO\
    \ (\xA74.1)"
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 255000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: fewer_drops
  text: PPO was subject to oscillations and drops during the training; MAP-Elites'
    best never drops (Discussion)
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 0
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: 0.2
  low: null
  high: null
  param: null
- kind: narrower_configs
  text: MAP-Elites is more robust across hyper-parameters (abstract; Discussion)
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 75000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: increases_with
  text: PPO is less robust especially for small batch sizes (Discussion)
  note: ''
  a: ppo
  b: ppo
  metric: paper
  paper_frames: 75000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: algorithm.frames_per_batch
- kind: tips_over_more
  text: "Open-loop PPO's gaits quite often flip the hexapod over and walk upside-down,\
    \ the \"tip-over\" gait (\xA74.1; Discussion)"
  note: ''
  a: ppo
  b: map_elites
  metric: paper
  paper_frames: 255000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: all_below
  text: None of the PPO configs on the long horizon was statistically competitive
    against MAP-Elites (Discussion)
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 255000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
budgets:
  smoke:
    search:
      frames: 20000
      configs:
        map_elites: 2
        ppo: 2
        random_search: 1
      replications:
        map_elites: 2
        ppo: 2
        random_search: 2
    final:
      frames: 30000
      select: best
      top: 1
      replications: 2
    log_every: 13320
    checkpoint_every: 10000
    threads_per_run: 1
    overrides:
      map_elites:
      - algorithm.batch_size=20
      - env.num_envs=20
      random_search:
      - algorithm.population_size=20
      - env.num_envs=20
      ppo:
      - algorithm.frames_per_batch=2048
      - env.num_envs=16
      - algorithm.num_epochs=2
      - algorithm.num_minibatches=4
    note: 'The whole pipeline at a test''s size: populations of 20, PPO batches of
      2 Ki frames with 2 epochs of 4 minibatches, 2 sampled configs per searched algorithm.
      Numbers mean nothing.'
  laptop:
    search: null
    final:
      frames: 2997000
      select: base
      top: 1
      replications: 10
    log_every: 333000
    checkpoint_every: 999000
    threads_per_run: 1
    overrides: {}
    note: 'About an hour on 2 cores: the paper''s selected configs (its Table 1) with
      10 seeds each at 3 M frames per run (the paper: 20 seeds at 255 M, after a search
      over 370 PPO and 220 MAP-Elites configs at 75 M, which does not fit here). PPO
      runs whole batches of 32 Ki frames up to the horizon (2,981,888 frames), the
      others whole generations of 200.'
  laptop_search:
    search:
      frames: 333000
      configs:
        map_elites: 8
        ppo: 16
        random_search: 1
      replications:
        map_elites: 2
        ppo: 2
        random_search: 2
    final:
      frames: 799200
      select: best
      top: 3
      replications: 10
    log_every: 133200
    checkpoint_every: 399600
    threads_per_run: 1
    reevaluation: null
    reevaluation_every: null
    overrides: {}
    note: 'The paper''s two phases at laptop size: 16 sampled PPO configs and 8 MAP-Elites
      configs (random search: its one config) x 2 seeds at 333 k frames (MAP-Elites:
      its random start and 3 generations), then the best 3 configs of each by the
      search''s median on 10 fresh seeds at 799 k frames (its random start and 10
      generations) (the paper: 370 PPO and 220 MAP-Elites configs at 75 M, then the
      best 4 x 20 seeds at 255 M). The report compares the first of the 3 (the search''s
      best, chosen on runs the comparison does not use) and tests every PPO finalist
      against MAP-Elites; docs/study.md says why it does not report the best on the
      long horizon, as the paper does. The study first ran with 1 finalist each (2.5
      hours) and was then continued with 3 (the same command).'
  paper:
    search:
      frames: 75000000
      configs:
        map_elites: 220
        ppo: 370
        random_search: 1
      replications:
        map_elites: 3
        ppo: 4
        random_search: 3
    final:
      frames: 255000000
      select: best
      top: 4
      replications: 20
    log_every: 4995000
    checkpoint_every: 10000000
    threads_per_run: 1
    overrides: {}
    note: "The paper's counts (\xA74.1): about 2,500 hours of this 2-core machine\
      \ by the dry run."
study_dir: /work/main/results/open_loop_laptop_search
command: hexrl study configs/study/open_loop.yaml budget=laptop_search study_dir=results/open_loop_laptop_search
