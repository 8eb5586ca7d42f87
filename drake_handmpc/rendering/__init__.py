"""Rendering: pictures of a logged run, made after it, from its log.

- :mod:`.render`: the 3-D video, rendered offscreen by Drake;
- :mod:`.overlay`: what the video draws on each frame (arrows, caption, mode timeline);
- :mod:`.animation`: the 2-D matplotlib fallback where no renderer is available.

May import: core, environment, stations.
"""
