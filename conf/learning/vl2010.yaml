# (23) with the learning rate experiment=vl2010 uses (alpha = 10).
defaults:
  - normalized_gradient
alpha: 10.0   # alpha_c of (23): faster learning, for the known-solution check (DESIGN §8)
