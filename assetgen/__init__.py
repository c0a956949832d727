"""assetgen: scripted dialogue to talking-head animation assets."""
__version__ = "0.1.0"
