"""Did the task converge? The bake's verdict on its error norms ||e(t)|| (eq. 2 promises
||e(t)|| = ||e(0)|| exp(-lambda t)): reached, still on its way, or not reduced at all.

``verdict`` takes the norms of the baked frames (numbers, first to last) and says, in plain words,
what an animator should know when the last one is above ``REACHED``. A task the joints cannot
reduce (locked or held at their limits, a target that moves with the head, a feature the chain has
no motion for) is ``NOT_REDUCED``: its bake is refused and nothing changes.
"""

#: an image error this small is reached (normalized image coordinates: 0.01 is 0.5 % of the image)
REACHED = 0.01
#: a task whose error never came below this share of its first (and ends above REACHED) was not reduced
NOT_REDUCED_SHARE = 0.9

OK, ON_ITS_WAY, NOT_REDUCED = "OK", "ON_ITS_WAY", "NOT_REDUCED"


def verdict(norms, reached=REACHED):
    """(kind, message): ``OK`` and "" when the last norm is at most ``reached`` (or there is no step
    to judge: fewer than two frames); ``NOT_REDUCED`` when the error started above ``reached`` and
    never came below ``NOT_REDUCED_SHARE`` of its first value; else ``ON_ITS_WAY`` (it came down
    but not enough, or the target ran ahead of it)."""
    norms = [float(n) for n in norms]
    if len(norms) < 2 or norms[-1] <= reached:
        return OK, ""
    first, last = norms[0], norms[-1]
    if first > reached and min(norms[1:]) >= NOT_REDUCED_SHARE * first:
        return NOT_REDUCED, (f"the image error did not come down ({first:.3g} at the first frame, {last:.3g} at "
                             f"the last): the chain's joints cannot turn the eye toward the target (they are "
                             f"locked or held at their limits, or the target moves with the head)")
    return ON_ITS_WAY, (f"the image error is still {last:.3g} at the last frame ({first:.3g} at the first): "
                        f"bake more frames or raise the gain; or the target moves faster than the gain follows, or lies "
                        f"beyond the joints' limits")
