"""Engines: the machinery that registered methods are built from, not methods themselves.

- :mod:`.ga`: the genetic-algorithm loop with Adaptive Pursuit operator selection (ABE, NBE);
- :mod:`.lattice_model`: the pruned time-expanded graph and its coverage incidence;
- :mod:`.walk_model`: the one MILP builder of the walk model (``milp``, ``lns`` windows);
- :mod:`.lns_window`: the exact branch and bound of one ``lns`` window;
- :mod:`.bounds`: upper bounds on the lattice optimum for any grid size.
"""
