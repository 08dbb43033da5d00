"""APF driving for highway-env with relative-velocity focal ellipses (see README.md).

Nothing is imported here: `import apf_highway.errors` stays cheap and has no side effects.
"""
