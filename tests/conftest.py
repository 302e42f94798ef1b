"""Suite-wide settings: no network, no wandb uploads, full Hydra errors, headless plots."""

import os

os.environ.setdefault("WANDB_MODE", "disabled")
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("HYDRA_FULL_ERROR", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
