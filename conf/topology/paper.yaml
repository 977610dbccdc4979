# Fig. 1: directed and weighted (DESIGN §7.8); in-degrees d = (0.2, 1.0, 0.8). Row i lists a_ij.
_target_: drcc_torch.models.topology.Topology
adjacency:        # a_ij >= 0: follower i hears follower j with this weight; a_ii = 0
  - [0.0, 0.1, 0.1]
  - [0.5, 0.0, 0.5]
  - [0.4, 0.4, 0.0]
pinning: [1.0, 0.0, 0.0]   # c_i >= 0: the leader's weight at follower i (only follower 1 hears it)
