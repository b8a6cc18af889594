"""Engines: the machinery that registered methods are built from, not methods themselves.

- :mod:`.ga`: the genetic-algorithm loop with Adaptive Pursuit operator selection (ABE, NBE);
- :mod:`.lattice_model`: the pruned time-expanded graph and its coverage incidence;
- :mod:`.walk_model`: the one MILP builder of the walk model (``milp``, ``lns`` windows);
- :mod:`.lns_window`: the exact branch and bound of one ``lns`` window;
- :mod:`.lattice_relaxations`: upper bounds on the lattice optimum for any grid size (the
  relaxations behind the ``bound`` method and ``exact``'s pricing);
- :mod:`.anyangle_relaxations`: upper bounds on the any-angle optimum (behind ``anyangle-bound``);
- :mod:`.closure`: ``exact``'s reduced graph, its Lagrangian arc fixing and branch and bound;
- :mod:`.shortest_walk`: the shortest smooth lattice walk around the zones (``shortest``, the GAs'
  seed on instances with zones).
"""
