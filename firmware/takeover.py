"""Fail-operational fleet: a silent robot's targets taken over by the others
(beyond the paper; see the README, "A dead robot's targets").

Every robot is configured with the whole mission: every target and the
robot that owns it (`Config.mission`, `Config.owners`). Each keeps, per
mission target, the robot responsible for it (`fw.resp`: the owner at
first) and whether it is known to be sprayed (`fw.seen`), and learns the
second from the itinerary frames it hears: a robot that is heard spraying
at the spray point of a target it is responsible for, and later heard not
spraying, has sprayed it (its firmware stops a spray only when the spray
time is over; a robot that dies mid-spray is never heard to stop, so the
target counts as not sprayed).

Rules, each computed alike by every robot from what it heard:
1. Takeover: a robot silent for `takeover_ms` within radio range (not
   driven out of it, not home and done) is taken over by the robots that
   hear each other — if they are a majority of the fleet (or exactly half
   with its lowest id among them: a robot cannot tell a dead peer from a
   cut-off one, and two halves of a partition must not both take over).
   Every target it is responsible for is split among those robots in
   rows: the rows in order, cut into contiguous blocks of about equal
   target counts, one block per robot in id order (never the silent robot:
   it may be back by then); each robot sprays the targets of its block it
   does not know sprayed. The split uses only what all of them know alike
   (the mission, who is responsible for what, the robots heard), never
   which sprays each happened to hear, so every robot cuts the rows the
   same way. Each robot splits when it decides (then the silent robot's
   last frames are its news of it), and adds its block to its plan in its
   next siding; the split is recorded in `resp`, so a robot that dies
   later passes on what it took in the same way.
2. Coming back: a robot that was silent (cut off) and is heard again
   keeps its own targets until a robot that took it over tells it so:
   every taker that hears it again says so in its frames (a note in the
   echo slot, when it has no claim to echo: echo_robot = its own id,
   echo_seq = the robot it took; a robot never echoes itself, so the note
   cannot be taken for an echo, and older firmware ignores it). Told, the
   returning robot splits all its targets as rule 1 did (the same targets,
   the same robots) and gives away, of what it has not sprayed, the block
   of each robot that told it -- only theirs: the others may not have
   taken it over at all (their takeover time had not come when it was
   heard again; chaos 2026-12-25, run 162: one robot took over, the
   returning one gave all its targets away, and four were sprayed by
   nobody). Nobody told, nothing is given: in a fleet-wide receive outage
   each robot is alone, no majority anywhere, nobody took anything over.

What a robot took it keeps: a target the returning robot sprayed while
cut off (unseen by the takers) is sprayed twice, the safe failure (never
skipped). Safety is untouched: taken targets are ordinary targets of the
plan, and a silent robot's body and last claims stay where they were
(firmware/claims.py).

check(), watch() and note() run on the tick and allocate nothing; take()
and give() re-plan (they may allocate).
"""
from firmware.itinerary import SPRAYING, DONE

NOBODY = 255            # resp of a target nobody in my view is to spray


def watch(fw, i):
    """A frame of peer slot i was taken: follow its spray."""
    p = fw.peers.its[i]
    if p.echo and p.echo_robot == p.robot and p.echo_seq == fw.cfg.robot:
        r = p.robot                 # rule 2: it took me over
        if not fw.told[r >> 3] & (1 << (r & 7)):
            fw.told[r >> 3] |= 1 << (r & 7)
            fw.give = 1
    if fw.spr_robot[i] != p.robot:
        fw.spr_robot[i] = p.robot
        fw.spr_m[i] = -1
    if p.state == SPRAYING:
        if fw.spr_m[i] < 0:
            fw.spr_m[i] = _match(fw, i)
    elif fw.spr_m[i] >= 0:
        see(fw, fw.spr_m[i])
        fw.spr_m[i] = -1


def _match(fw, i):
    # the mission target of peer i's spray point among those its robot is
    # responsible for (in my view) and not known sprayed (-1: none; never
    # another robot's target: that could leave a plant unsprayed)
    return _find(fw, fw.plm.row_of_t(fw.peers.tt[i]), fw.peers.ts[i], fw.peers.its[i].robot)


def _find(fw, row, s, r):
    for m in range(len(fw.mrow)):
        if fw.mrow[m] == row and fw.resp[m] == r and _near(fw.m_s[m], s):
            if not seen(fw, m):
                return m
    return -1


def _near(a, b):
    d = a - b
    return -50 <= d <= 50


def see(fw, m):
    fw.seen[m >> 3] |= 1 << (m & 7)


def seen(fw, m):
    return fw.seen[m >> 3] & (1 << (m & 7))


def check(fw):
    """Per tick: rule 1; sets fw.due to a robot to take over. (The silent
    peer is looked for first: most ticks there is none, and the count of
    the group is not needed.)"""
    if not fw.cfg.takeover_ms:
        return
    for i in range(fw.peers.n):
        if _due(fw, i):
            if _majority(fw, _group(fw)):
                fw.due = fw.peers.its[i].robot
            return


def _alive(fw, i):
    return not fw.peers.silent(i, fw.now, fw.cfg.peer_timeout_ms)


def _group(fw):
    # me and the robots I hear (home or not)
    g = 1
    for i in range(fw.peers.n):
        if _alive(fw, i):
            g += 1
    return g


def _majority(fw, g):
    if 2 * g > fw.cfg.fleet:
        return True
    if 2 * g < fw.cfg.fleet:
        return False
    low = fw.cfg.robot
    for i in range(fw.peers.n):
        if _alive(fw, i) and fw.peers.its[i].robot < low:
            low = fw.peers.its[i].robot
    return low == 0                 # (robot 0 is in my half)


def _due(fw, i):
    p = fw.peers
    r = p.its[i].robot
    if fw.taken[r >> 3] & (1 << (r & 7)):
        return False
    if not p.silent(i, fw.now, fw.cfg.takeover_ms) or p.away(i, fw.now):
        return False
    return p.its[i].state != DONE


def note(fw):
    """Rule 2, per frame with no claim to echo: name, in turn, a robot I
    took over and hear again, not home and done (my frame's echo slot
    carries my own id and its id)."""
    j = _to_tell(fw)
    if j >= 0:
        fw.me.echo = 1
        fw.me.echo_robot = fw.cfg.robot
        fw.me.echo_seq = fw.peers.its[j].robot
        fw.note_i = j


def _to_tell(fw):
    # (small: MicroPython keeps a small call frame off the heap)
    p = fw.peers
    j = fw.note_i
    for _ in range(p.n):
        j = j + 1 if j + 1 < p.n else 0
        if _owed_a_note(fw, p.its[j]) and _alive(fw, j):
            return j
    return -1


def _owed_a_note(fw, it):
    # a robot I took over, not home and done
    r = it.robot
    return fw.taken[r >> 3] & (1 << (r & 7)) and it.state != DONE


# -- re-planning (may allocate) -------------------------------------------------
def take(fw, r):
    """Rule 1 for silent robot r: split every target it is responsible for
    among the robots I hear and me. -> how many came to me that I do not
    know sprayed (those I spray)."""
    fw.taken[r >> 3] |= 1 << (r & 7)
    fw.took = 1
    who = [q for q in _heard(fw) if q != r]     # (never itself: it may be back)
    who.append(fw.cfg.robot)
    return _split(fw, _all(fw, r), who)


def give(fw):
    """Rule 2: robots I hear took me over: my targets are split among the
    robots I hear (not me), as rule 1 split them, and the blocks of those
    that told me so are theirs now. -> how many of those I had not sprayed
    and held till now (-1: I hear nobody now; told again, I give then)."""
    who = _heard(fw)
    for r in range(256):
        if fw.told[r >> 3] & (1 << (r & 7)) and r not in who:
            fw.told[r >> 3] &= ~(1 << (r & 7))      # (told again, I give then)
    if not who:
        return -1
    return _split(fw, _all(fw, fw.cfg.robot), who, fw.told)


def _heard(fw):
    return [fw.peers.its[i].robot for i in range(fw.peers.n) if _alive(fw, i)]


def _all(fw, r):
    # Every target r is responsible for, sprayed or not: rows in order,
    # along each row by s. (Not only those not known sprayed: which of r's
    # sprays a robot heard depends on its radio, so splitting those would
    # cut the rows differently in each robot's view, and a target that X
    # puts in Y's block while Y puts it in X's is sprayed by nobody. The
    # split of all of them is the same in every view.)
    out = [m for m in range(len(fw.mrow)) if fw.resp[m] == r]
    out.sort(key=lambda m: (fw.mrow[m], fw.m_s[m], m))
    return out


def _split(fw, tg, who, only=None):
    # `tg` into contiguous blocks of ~equal counts, one per robot of `who`
    # in id order -> how many came to me that I do not know sprayed; with
    # `only` (a bit per id), only the blocks of those robots are assigned
    # -> how many of them left me that I did not know sprayed
    who.sort()
    n = len(tg)
    k_n = 0
    for k in range(n):
        # whole rows stay in one block: a row goes where its first target does
        m = tg[k]
        r = who[(_row_start(fw, tg, k) * len(who)) // n]
        if only is None:
            k_n += r == fw.cfg.robot and not seen(fw, m)
        elif only[r >> 3] & (1 << (r & 7)):
            k_n += fw.resp[m] != r and not seen(fw, m)
        else:
            continue
        fw.resp[m] = r
    return k_n


def _row_start(fw, tg, k):
    while k > 0 and fw.mrow[tg[k - 1]] == fw.mrow[tg[k]]:
        k -= 1
    return k
