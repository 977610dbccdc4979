# Fig. 1: directed and weighted (DESIGN §7.8); in-degrees d = (0.2, 1.0, 0.8). Row i lists a_ij.
_target_: drcc_torch.models.topology.Topology
adjacency:
  - [0.0, 0.1, 0.1]
  - [0.5, 0.0, 0.5]
  - [0.4, 0.4, 0.0]
pinning: [1.0, 0.0, 0.0]
