"""One run and its variants: the run spec and result, the runner (one world, step by step), the
fused loop (a whole run compiled) and lockstep (many worlds of one engine model), the recorder,
ensemble members, the suspect status, a run's identity hash and interruption handling."""
