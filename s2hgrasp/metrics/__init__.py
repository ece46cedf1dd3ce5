"""Grasp-quality metrics: penetration, simulation displacement, contact, diversity."""
