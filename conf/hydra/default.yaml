# Every run, single or multirun, goes under paths.output_root.
run:
  dir: ${paths.output_root}/${task_name}/runs/${now:%Y-%m-%d}_${now:%H-%M-%S}
sweep:
  dir: ${paths.output_root}/${task_name}/multiruns/${now:%Y-%m-%d}_${now:%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  name: ${task_name}
  chdir: false
