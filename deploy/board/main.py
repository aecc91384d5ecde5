# main.py on the board: the robot, from mission.json and board.json beside
# it. (Ctrl-C in `mpremote repl` stops it; `mpremote reset` starts it again.)
from firmware.boards import board_main

board_main.main()
