# The eye camera as the trials recorded before 2026-12-25 (02b0c92) saw it: TinyRenderer
# draws the table's box. Give it to a sweep, tools/trial or bench/rerun_rows.py
# (--params-file results/table-render-mesh.yaml) to run those trials again.
/gaze_sim:
  ros__parameters:
    table_render: "mesh"
