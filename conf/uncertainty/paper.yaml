# d = scale * 5 sin(x1) cos(x2), bound = bound_scale * ||x||. bound_scale 1 is the paper's (it violates
# Assumption 1, DESIGN §7.7; the run reports how often); 5 satisfies it.
_target_: drcc_torch.models.uncertainty.PaperUncertainty
scale: 1.0
bound_scale: 1.0
