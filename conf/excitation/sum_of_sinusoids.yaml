# n(t) = sin^2 t cos t + sin^2 2t cos 0.1t + sin^2(-1.2t) cos 0.5t + sin^5 t, times amplitude, for t < t_end.
_target_: drcc_torch.models.excitation.SumOfSinusoids
amplitude: 1.0    # multiplies n(t); finite
t_end: 80.0       # simulated seconds: the probe stops here (inf: the whole run)
