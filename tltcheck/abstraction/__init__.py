"""Sound finite abstractions of continuous dynamics with bounded disturbance.

``dynamics``    the models (growth bounds, image boxes)
``transitions`` grids, input sets, regions, the abstract transition relation and its cache
``scenario``    scenario files (``tltcheck.scenario/1``)
``simulation``  the concrete closed loop on the continuous model
"""
