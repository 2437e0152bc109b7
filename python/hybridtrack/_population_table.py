"""The population skeleton (hybridtrack.population): written by ``python bench/make_population.py``
from ../shared/data/mocap; do not edit. Actors: CMU 09, CMU 35, HDM05 dg, HDM05 tr."""

ACTORS = ('CMU 09', 'CMU 35', 'HDM05 dg', 'HDM05 tr')
#: The mean normalised symmetric skeleton: BodyDimensions.to_array() without the model entry, / stature.
MEAN = (
    0.231897, 0.171317, 0.115676, 0.171317, 0.115676, 0.241145,
    0.264579, 0.241145, 0.264579, 0.163906, 0.082962, 0.026584,
    0.016906, 0.026584, 0.016906, 0.039256, 0.032757, 0.039256,
    0.032757, 0.050432, 0.055308, 0.126079, -0.007237, 0.255223,
    -0.126079, -0.007237, 0.255223, 0.053845, 0.035419, -0.056830,
    -0.053845, 0.035419, -0.056830, 0.000000, 0.000000, 0.231897,
    0.047593, 0.041644,
)
#: The actors' mean stature (mm).
STATURE_MM = 1681.1
#: The spread of each factor's coordinate among the actors (log ratios; offsets in mm).
SD = {
    'torso': 0.1443,
    'head': 0.0910,
    'legs': 0.0350,
    'shanks': 0.0283,
    'arms': 0.0826,
    'forearms': 0.0423,
    'shoulders': 0.1466,
    'shoulder_height': 0.0849,
    'shoulder_forward': 27.4702,
    'hips': 0.0492,
    'hip_height': 5.4139,
    'hip_forward': 13.1231,
}
