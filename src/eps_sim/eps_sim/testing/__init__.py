"""Test toolkit for eps_sim users: isolated contexts, a stepped sim clock, simulator nodes, capture, oracles."""
