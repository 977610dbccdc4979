# x0' = S x0, integrated with the followers. The default is a unit-frequency oscillator.
_target_: drcc_torch.models.leaders.LinearLeader
S: [[0.0, 1.0], [-1.0, 0.0]]
initial: [1.0, 0.0]
