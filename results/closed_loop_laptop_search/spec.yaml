name: closed_loop
controller: closed_loop
seed: 0
budget: laptop_search
algorithms:
  map_elites:
    config: ../map_elites/closed_loop.yaml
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
        - - 3
          - 3
        - - 3
          - 4
        - - 4
          - 4
        - - 4
          - 5
        - - 5
          - 5
        - - 5
          - 6
        - - 6
          - 6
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
    config: ../ppo/closed_loop.yaml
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
        kind: choice
        low: null
        high: null
        values:
        - 16384
        - 32768
        - 65536
        unit: 1
        zero_probability: 0.0
        steps_per_env: 512
      algorithm.hidden:
        kind: choice
        low: null
        high: null
        values:
        - - 2
          - 2
        - - 3
          - 3
        - - 3
          - 4
        - - 4
          - 4
        - - 4
          - 5
        - - 5
          - 5
        - - 5
          - 6
        - - 6
          - 6
        unit: 1
        zero_probability: 0.0
        steps_per_env: null
  random_search:
    config: ../random_search/closed_loop.yaml
    label: random search
    metrics:
      paper: train/best_distance
      evaluated: eval/distance
    search: {}
claims:
- kind: greater
  text: "Closed loop, MAP-Elites ends above PPO (\xA74.2: medians of about 6.9 vs\
    \ 6.6 m)"
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 1600000000
  paper_a: 6.9
  paper_b: 6.6
  paper_p: 0.0006
  paper_n: 20
  threshold: null
  low: null
  high: null
  param: null
- kind: greater
  text: "Closed loop, MAP-Elites ends above PPO (\xA74.2), judged on the corrected\
    \ archive"
  note: 'hexrl''s correction (the budgets with `reevaluation`): every elite''s median
    over the same seeded noisy starts; PPO''s mean action over the same starts'
  a: map_elites
  b: ppo
  metric: corrected
  paper_frames: 1600000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: elites_above
  text: "MAP-Elites' archives hold 3 to 25 controllers above PPO's median (\xA74.2,\
    \ Fig. 1 right)"
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 1600000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: 3.0
  high: 25.0
  param: null
- kind: narrower
  text: MAP-Elites is more robust across seeds (abstract)
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 1600000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: overtakes
  text: "PPO ascends quicker; MAP-Elites needs a longer horizon to dominate (\xA7\
    4.2; Discussion)"
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 1600000000
  paper_a: null
  paper_b: null
  paper_p: null
  paper_n: null
  threshold: null
  low: null
  high: null
  param: null
- kind: narrower_configs
  text: "After 533M frames MAP-Elites' configs vary less than PPO's (\xA74.2, Fig.\
    \ 2 left)"
  note: ''
  a: map_elites
  b: ppo
  metric: paper
  paper_frames: 533000000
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
      frames: 13320
      configs:
        map_elites: 2
        ppo: 2
        random_search: 1
      replications:
        map_elites: 2
        ppo: 2
        random_search: 2
    final:
      frames: 19980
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
      - algorithm.compile=false
    note: 'The whole pipeline at a test''s size: populations of 20, PPO batches of
      2 Ki frames with 2 epochs of 4 minibatches (eager: the compiled update has tests
      of its own), 2 sampled configs per searched algorithm. Numbers mean nothing.'
  laptop:
    search: null
    final:
      frames: 1998000
      select: base
      top: 1
      replications: 10
    log_every: 333000
    checkpoint_every: 666000
    threads_per_run: 1
    overrides: {}
    note: 'The paper''s selected configs (its Table 1) with 10 seeds each at 2 M frames
      per run (the paper: 20 seeds at 1.6 B, after 50 configs x 3 seeds at 533 M per
      algorithm, which does not fit here). The dry run''s first-steps speeds put it
      at about 40 minutes on 2 cores; evolved closed-loop gaits make more contacts
      and run slower than random ones.'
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
      generations) (the paper: 50 configs x 3 seeds at 533 M per algorithm, then the
      best x 20 seeds at 1.6 B). The report compares the first of the 3 (the search''s
      best, as the paper''s closed-loop rule takes it) and names the best of the 3
      on the long horizon (the paper''s open-loop rule). The study first ran with
      1 finalist each (1.5 hours) and was then continued with 3 (the same command).'
  paper:
    search:
      frames: 533000000
      configs:
        map_elites: 50
        ppo: 50
        random_search: 1
      replications:
        map_elites: 3
        ppo: 3
        random_search: 3
    final:
      frames: 1598599800
      select: best
      top: 1
      replications: 20
    log_every: 19980000
    checkpoint_every: 20000000
    threads_per_run: 1
    overrides: {}
    note: "The paper's counts (\xA74.2): about 2,800 hours of this 2-core machine\
      \ by the dry run."
study_dir: /work/studies/closed_loop_laptop_search
command: hexrl study configs/study/closed_loop.yaml budget=laptop_search study_dir=/work/studies/closed_loop_laptop_search
