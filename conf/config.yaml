# Root config: a defaults list. An experiment (conf/exp/<name>.yaml) swaps groups and patches keys.
defaults:
  - /schema/root@_here_
  - _self_
  - sim: arm2d
  - task: arm_reach
  - perception: none
  - algo: dqn
  - logger: mcap
  - dataset: null
  - randomize: none                # domain randomisation per episode (conf/randomize/)
  - optional exp: null
  - launcher: joblib               # ray | submitit_local (conf/launcher/)

exp_name: ${uwrl_experiment:${oc.select:hydra.runtime.choices.exp,null}}   # the chosen experiment's file name

hydra:
  run:
    dir: outputs/${exp_name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/${exp_name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    sweep_summary:
      _target_: uwrl.train.sweep.SweepSummary
