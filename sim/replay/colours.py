"""Robot colours shared by every picture, the replay page and the MCAP
scene: none is the targets' red or the crop rows' green."""

# tab20 without its greens and reds, dark shades first
ROBOT_RGB = ((31, 119, 180), (255, 127, 14), (148, 103, 189), (140, 86, 75),
             (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
             (174, 199, 232), (255, 187, 120), (197, 176, 213), (196, 156, 148),
             (247, 182, 210), (199, 199, 199), (219, 219, 141), (158, 218, 229))


def robot_rgb(k):
    """(r, g, b) 0..255 of the k-th robot (cycles after 16)."""
    return ROBOT_RGB[k % len(ROBOT_RGB)]


def robot_colour(k):
    """The same as a matplotlib colour (0..1)."""
    r, g, b = robot_rgb(k)
    return (r / 255.0, g / 255.0, b / 255.0)


TARGET_RGB = {"unsprayed": (214, 39, 40), "sprayed": (44, 160, 44)}

# state colours (timeline.png, the replay page): none is the targets' red or
# the crop rows' green, except spraying (it is the spray)
STATE_COLOURS = {"garage": "#d9d9d9", "to_row": "#9ecae1", "in_row": "#3182bd",
                 "spraying": "#31a354", "waiting": "#fd8d3c", "detour": "#9467bd",
                 "homing": "#8c6d31", "done": "#f0f0f0", "no_fix": "#000000"}
