"""cmdea: drive-by estimation of CA mortar disengagement under slab track.

A passing train's front-wheel acceleration is compared with a vehicle–slab-track coupled
model, and a genetic algorithm with a shifting window finds the disengagement degree of every
0.65 m unit of the CA mortar layer (Shi et al., Shock and Vibration 2019, 4281514).
"""

__version__ = "0.1.0"
