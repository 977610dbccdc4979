# Vamvoudakis & Lewis (2010): V* = 0.5 x1^2 + x2^2 with Q = I, R = 1 (DESIGN §8).
_target_: drcc_torch.models.systems.VL2010
