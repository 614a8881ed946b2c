# The closed-loop comparison judged on what the policies do from noisy starts (hexrl's
# addition; the paper's Discussion: "stochastic injection into MAP-Elites proves to be
# troublesome"). Every closed-loop episode starts from a noisy pose (reset noise 0.1, the
# lab's PPO code's default), and MAP-Elites keeps each elite on the strength of one such
# episode. Here each run ends with every elite (PPO: its mean action; random search: its
# best) re-run from the same seeded starts, and the `corrected` view reads the corrected
# archive's best (Flageat & Cully's Uncertain QD). MAP-Elites with sampling evaluates each
# offspring from `samples` noisy starts and keeps the medians, at the same training frames.
# Run:  hexrl study configs/study/closed_loop_uqd.yaml budget=laptop   (--dry-run prints the plan)
# The paper's text's deterministic environment ("The environment is deterministic", §3) is
# one override away (docs/study.md says what each setting can claim):
#       hexrl study configs/study/closed_loop_uqd.yaml budget=laptop \
#           'overrides=[env.reset_noise_scale=0]' study_dir=studies/closed_loop_uqd-noise0
name: closed_loop_uqd
controller: closed_loop
seed: 0
budget: smoke
algorithms:
  map_elites:
    config: ../map_elites/closed_loop.yaml   # the paper's selected settings
    label: MAP-Elites
    metrics: {paper: train/best_distance, evaluated: eval/distance}
  map_elites_sampling:
    algorithm: map_elites
    config: ../map_elites/closed_loop.yaml
    label: MAP-Elites with sampling
    metrics: {paper: train/best_distance, evaluated: eval/distance}
  ppo:
    config: ../ppo/closed_loop.yaml
    label: PPO
    metrics: {paper: train/distance_mean, evaluated: eval/distance}
  random_search:
    config: ../random_search/closed_loop.yaml  # a control: the paper has no random search
    label: random search
    metrics: {paper: train/best_distance, evaluated: eval/distance}
claims:
  - kind: greater
    text: "Closed loop, MAP-Elites ends above PPO (§4.2), as the paper compares them"
    a: map_elites
    b: ppo
    paper_frames: 1_600_000_000
    paper_a: 6.9
    paper_b: 6.6
    paper_p: 0.0006
    paper_n: 20
  - kind: greater
    text: "Closed loop, MAP-Elites ends above PPO (§4.2), judged on the corrected archive"
    note: "hexrl's correction: every elite's median over the same seeded noisy starts"
    a: map_elites
    b: ppo
    metric: corrected
    paper_frames: 1_600_000_000
  - kind: greater
    text: "Sampling episodes per offspring ends above one episode each, on the corrected archive"
    note: "not the paper's: Uncertain QD's sampling at equal training frames"
    a: map_elites_sampling
    b: map_elites
    metric: corrected
    paper_frames: 1_600_000_000
budgets:
  smoke:
    note: >-
      The whole pipeline at a test's size: populations of 20 (sampling: 2 episodes each),
      PPO batches of 2 Ki frames with 2 epochs of 4 minibatches, each run's end
      re-evaluated from 2 starts. Numbers mean nothing.
    final: {frames: 26_640, select: base, replications: 2}
    log_every: 13_320             # 2 generations of 20 (sampling: 1 of 20 x 2)
    checkpoint_every: 13_320
    reevaluation: 2
    overrides:
      map_elites: [algorithm.batch_size=20, env.num_envs=20]
      map_elites_sampling: [algorithm.batch_size=20, env.num_envs=20, algorithm.samples=2,
                            algorithm.initial_batches=1]
      random_search: [algorithm.population_size=20, env.num_envs=20]
      ppo: [algorithm.frames_per_batch=2048, env.num_envs=16, algorithm.num_epochs=2,
            algorithm.num_minibatches=4, algorithm.compile=false]
  laptop:
    note: >-
      The paper's selected configs (its Table 1) with 10 seeds each at 1.07 M frames per run
      (MAP-Elites: its random start of 2 batches of 200 and 14 generations; with 4 samples
      per offspring: a random start of 1 batch and 3 generations), every run's end
      re-evaluated from the same 8 seeded starts (every elite of an archive: hexrl's
      choice of 8 for a laptop; the Uncertain QD papers use 512 for final archives).
      Re-evaluating the archives costs about as many frames again as training them.
    final: {frames: 1_065_600, select: base, replications: 10}
    log_every: 532_800            # 8 batches of 200; 2 with 4 samples each
    checkpoint_every: 532_800
    reevaluation: 8
    overrides:
      map_elites_sampling: [algorithm.samples=4, algorithm.initial_batches=1]
