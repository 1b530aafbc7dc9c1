"""Eye Servo's procedural walk: numpy only, feet planned over the root path the bake computed.

* ``footsteps``: footholds and ankle targets per frame that never slide, and the two-bone
  knee that reaches them (Courty et al. 2001, section 4.2, the locomotion module).
"""

from .footsteps import FootPlan, plan_feet, two_bone_knee

__all__ = ["FootPlan", "plan_feet", "two_bone_knee"]
