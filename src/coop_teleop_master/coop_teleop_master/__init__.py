"""Haptic master side: operator models, virtual plane, master node with energy tank."""
