# Views of a send buffer, one per length, made once: a radio driver sends
# k bytes of the firmware's send buffer without slicing it (a slice of a
# bytearray or a memoryview allocates on MicroPython).


def length_views(buf):
    """[memoryview(buf)[0:k] for every k from 0 to len(buf)]."""
    mv = memoryview(buf)
    return [mv[0:k] for k in range(len(buf) + 1)]
