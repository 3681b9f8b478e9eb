"""Frame sources: image files and folders (here), videos, cameras and RGB-D recordings."""
