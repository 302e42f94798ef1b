# Local parallel runs: each job in its own joblib (loky) worker process.
# n_jobs: concurrent runs (-1 = one per CPU core). joblib caps each worker's BLAS/OpenMP
# threads at cpu_count // n_jobs, so runs do not oversubscribe the machine.
#   python -m pdrl.run -m +experiment=fig2 hydra.launcher.n_jobs=8
defaults:
  - joblib

n_jobs: -1
