# d = scale * 5 sin(x1) cos(x2), bound = bound_scale * ||x||. bound_scale 1 is the paper's (it violates
# Assumption 1, DESIGN §7.7; the run reports how often); 5 satisfies it.
_target_: drcc_torch.models.uncertainty.PaperUncertainty
scale: 1.0          # multiplies d only, not its bound (0: no uncertainty); or one value per batch element
bound_scale: 1.0    # >= 0, multiplies the bound: 1 as printed (violates Assumption 1), 5 satisfies it
# absolute: the bound above, in the state (as printed). relative: bound_scale * 5|scale| * ||x_i - x0||,
# a Lipschitz bound of d(x_i) - d(x0) that vanishes at consensus, so that Gamma_i of (22) does too and the
# feedforward formulation (cost.feedforward=known) has a finite value (docs/learning.md, Formulations)
bound: absolute
