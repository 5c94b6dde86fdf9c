"""Latent priors: the PULSE-style student (LatentVae), its distillation from a frozen teacher
(VaeDistillation) and the prior artifacts later tasks load. Nothing here imports envs or train."""
