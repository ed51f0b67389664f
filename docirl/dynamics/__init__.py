"""Dynamics models of T(s' | s, a): the protocol (base), the DDM (EDM, score SDE) and the ensemble."""
