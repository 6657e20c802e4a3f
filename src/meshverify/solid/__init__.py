"""Shared solid mechanics for explicit methods: material updates (J2 plasticity), operators, walls."""
