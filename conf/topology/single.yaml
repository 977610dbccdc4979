# One follower pinned to the leader (c = 1, d = 0).
_target_: drcc_torch.models.topology.Topology
adjacency: [[0.0]]   # no neighbours
pinning: [1.0]       # c = 1: the follower hears the leader
