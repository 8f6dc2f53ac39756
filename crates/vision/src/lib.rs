//! Depth image to contour: point clouds, PlanePCA normals and curvature, region growing, visual prior.
