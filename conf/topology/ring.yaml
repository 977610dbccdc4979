# A directed ring: follower i hears follower i - 1, the followers in `pinned` (0-based) hear the leader.
# topology=ring topology.num_agents=1000 for a large network.
_target_: drcc_torch.models.topology.Topology.ring
num_agents: 10
weight: 1.0
pinned: [0]
