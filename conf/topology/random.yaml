# A random directed graph: each follower hears 1..max_in_degree random others (weights drawn in [0.2, 1]), the
# ring edge i - 1 -> i among them so that every follower is reached; a share of the followers hears the leader.
# topology=random topology.num_agents=1000 for a large network.
_target_: drcc_torch.models.topology.Topology.random_bounded
num_agents: 10        # N, the number of followers
max_in_degree: 3      # the most neighbours a follower hears (its in-degree)
seed: 0               # draws the edges, their weights and the pinned followers (not the run's seed)
pinned_share: 0.1     # the share of the followers with pinning gain c_i = 1 (at least one)
