dds:
  cell_id: "cell one"
