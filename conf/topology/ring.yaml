# A directed ring: follower i hears follower i - 1, the followers in `pinned` (0-based) hear the leader.
# topology=ring topology.num_agents=1000 for a large network.
_target_: drcc_torch.models.topology.Topology.ring
num_agents: 10    # N, the number of followers
weight: 1.0       # a_i,i-1 of every edge of the ring
pinned: [0]       # the followers (0-based) with pinning gain c_i = 1; the others have 0
