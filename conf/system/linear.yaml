# x' = A x + B u. A and B accept a scalar (times identity), a flat list (diagonal) or a nested list.
_target_: drcc_torch.models.systems.LinearSystem
A: [[0.0, 1.0], [-1.0, -1.0]]   # the drift matrix, (n, n); n is its size
B: [[0.0], [1.0]]               # the input matrix, (n, m) (a flat list: one input column); Gbar = ||B||_2
