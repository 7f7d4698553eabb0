"""The figure pipeline: rows from the method configs (``rows``), the training stages
(``stages``), the resume cache (``cache``) and the evaluation of rows over seeds
(``figure``)."""
