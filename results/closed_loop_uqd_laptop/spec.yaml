name: closed_loop_uqd
controller: closed_loop
seed: 0
budget: laptop
algorithms:
  map_elites:
    config: ../map_elites/closed_loop.yaml
    algorithm: ''
    label: MAP-Elites
    metrics:
      paper: train/best_distance
      evaluated: eval/distance
      corrected: corrected/fitness
    search: {}
  map_elites_sampling:
    config: ../map_elites/closed_loop.yaml
    algorithm: map_elites
    label: MAP-Elites with sampling
    metrics:
      paper: train/best_distance
      evaluated: eval/distance
      corrected: corrected/fitness
    search: {}
  ppo:
    config: ../ppo/closed_loop.yaml
    algorithm: ''
    label: PPO
    metrics:
      paper: train/distance_mean
      evaluated: eval/distance
      corrected: corrected/fitness
    search: {}
  random_search:
    config: ../random_search/closed_loop.yaml
    algorithm: ''
    label: random search
    metrics:
      paper: train/best_distance
      evaluated: eval/distance
      corrected: corrected/fitness
    search: {}
claims:
- kind: greater
  text: "Closed loop, MAP-Elites ends above PPO (\xA74.2), as the paper compares them"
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
  note: 'hexrl''s correction: every elite''s median over the same seeded noisy starts'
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
- kind: greater
  text: Sampling episodes per offspring ends above one episode each, on the corrected
    archive
  note: 'not the paper''s: Uncertain QD''s sampling at equal training frames'
  a: map_elites_sampling
  b: map_elites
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
budgets:
  smoke:
    search: null
    final:
      frames: 26640
      select: base
      top: 1
      replications: 2
    log_every: 13320
    checkpoint_every: 13320
    threads_per_run: 1
    reevaluation: 2
    reevaluation_every: null
    overrides:
      map_elites:
      - algorithm.batch_size=20
      - env.num_envs=20
      map_elites_sampling:
      - algorithm.batch_size=20
      - env.num_envs=20
      - algorithm.samples=2
      - algorithm.initial_batches=1
      random_search:
      - algorithm.population_size=20
      - env.num_envs=20
      ppo:
      - algorithm.frames_per_batch=2048
      - env.num_envs=16
      - algorithm.num_epochs=2
      - algorithm.num_minibatches=4
      - algorithm.compile=false
    note: 'The whole pipeline at a test''s size: populations of 20 (sampling: 2 episodes
      each), PPO batches of 2 Ki frames with 2 epochs of 4 minibatches, each run''s
      end re-evaluated from 2 starts. Numbers mean nothing.'
  laptop:
    search: null
    final:
      frames: 1065600
      select: base
      top: 1
      replications: 10
    log_every: 532800
    checkpoint_every: 532800
    threads_per_run: 1
    reevaluation: 8
    reevaluation_every: null
    overrides:
      map_elites_sampling:
      - algorithm.samples=4
      - algorithm.initial_batches=1
    note: 'The paper''s selected configs (its Table 1) with 10 seeds each at 1.07
      M frames per run (MAP-Elites: its random start of 2 batches of 200 and 14 generations;
      with 4 samples per offspring: a random start of 1 batch and 3 generations),
      every run''s end re-evaluated from the same 8 seeded starts (every elite of
      an archive: hexrl''s choice of 8 for a laptop; the Uncertain QD papers use 512
      for final archives). Re-evaluating the archives costs about as many frames again
      as training them.'
overrides: []
study_dir: /work/studies/closed_loop_uqd_laptop
command: hexrl study configs/study/closed_loop_uqd.yaml budget=laptop study_dir=/work/studies/closed_loop_uqd_laptop
