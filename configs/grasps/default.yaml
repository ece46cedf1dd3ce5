# Grasp synthesis: the defaults of s2hgrasp.grasps.synthesize.SynthConfig, except:
torch_threads: 1  # the optimizer is small-tensor work; one thread avoids contention on 2 cores
