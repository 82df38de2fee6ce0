# Local processes through joblib (installed with agrl), the recipes' launcher:
#   agrl recipe NAME [hydra.launcher.n_jobs=N]
# The keys are hydra-joblib-launcher's (its JobLibLauncherConf, which checks them); the
# values are agrl's.
defaults:
  - schema/joblib@_here_  # the plugin's config (agrl.launchers stores it there)
  - _self_

n_jobs: 2                 # jobs at once (-1: one per core); the recipes pin threads=1, so
                          # that two jobs share a 2-core machine
# Others, as the plugin sets them: backend: null (loky's processes), prefer: processes,
# timeout: null, verbose: 0, batch_size, pre_dispatch, temp_folder, max_nbytes, mmap_mode.
