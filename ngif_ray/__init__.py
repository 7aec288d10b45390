"""Scale-out on Ray (the optional extra ``[ray]``): a Ray Data pipeline that meshes the frames of
many motions (``ngif_ray.batch``) and a Ray Serve deployment of the server's app (``ngif_ray.serve``).
The plain server never imports this package."""
