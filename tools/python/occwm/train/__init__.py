"""Training of the RoboOccWorld reference model (PyTorch).

    data.py            .occseq datasets: single frames (stage 1), token windows (stage 2), token cache
    common.py          config -> CLI, optimizer, lr schedule, checkpoints, resume, logging
    distributed.py     torchrun / torch.distributed helpers (gloo on CPU, nccl on GPU)
    train_tokenizer.py stage 1 entry point   python3 -m occwm.train.train_tokenizer ...
    train_world.py     stage 2 entry point   python3 -m occwm.train.train_world ...

See docs/training.md.
"""
