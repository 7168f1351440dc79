# The paper's sizes (VideoPose3D width 1024, long PPO budgets); needs a GPU or days.
base: default
