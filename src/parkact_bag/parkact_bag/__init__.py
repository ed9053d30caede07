"""parkact_bag: rosbag2-compatible MCAP: schema, writer, reader with recovery, recorder node, player node, report."""
