# One painted line on the 200x200 px attack canvas. Canvas x runs left to right across the
# road as the driver sees it, y from the far edge (row 0) to the near edge.
float32 center_x_px
float32 center_y_px
float32 rotation_deg   # [0, 180) counter-clockwise from the canvas x axis
float32 length_px
float32 width_px
uint8 color            # grey level 0 (black) .. 255
float32 opacity        # [0, 1]
