# Freeze the robot firmware into a MicroPython build for a board:
#
#   make -C ports/esp32 BOARD=ESP32_GENERIC FROZEN_MANIFEST=/path/to/ridgelink/deploy/board/manifest.py
#   make -C ports/rp2 BOARD=RPI_PICO FROZEN_MANIFEST=/path/to/ridgelink/deploy/board/manifest.py
#
# Frozen modules run from flash: the heap holds only the firmware's state.
# The list is gateway/board_image.py's BOARD_MODULES (a test keeps them equal).
include("$(PORT_DIR)/boards/manifest.py")

package(
    "firmware",
    files=(
        "__init__.py", "avoid.py", "claims.py", "crc.py", "field.py", "fixed.py", "gnss.py",
        "itinerary.py", "peers.py", "plan.py", "robot.py", "takeover.py",
        "boards/__init__.py", "boards/board_main.py", "boards/bno055.py", "boards/devices.py",
        "boards/espnow_radio.py", "boards/lora_radio.py", "boards/hil.py", "boards/link.py",
        "boards/memory.py", "boards/views.py",
    ),
    base_path="../..",
)

# A board with a LoRa modem also needs micropython-lib's driver:
# require("lora-sx126x")      # or require("lora-sx127x")
