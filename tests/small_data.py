"""Settings of the ship ``random`` recipe for the small datasets the tests train on.

At its defaults the recipe opens with two long hard-over turns (the extremes of the campaign,
for the 30,000 samples the main job takes); in a few thousand samples those would be most of the
data. Small datasets leave them out and keep varied episodes of rudder levels instead.
"""

VARIED_EPISODES = {"turn_fraction": 0.0, "opening_turns": False}
