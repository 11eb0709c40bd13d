"""Reading and writing recordings, scanner poses, trajectories and results."""
