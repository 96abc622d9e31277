# What an arm did to an entity, for the visual memory to keep its map honest.
uint8 GRASPED=0
uint8 PLACED=1
uint8 DROPPED=2
std_msgs/Header header
uint32 trial_id
string arm
uint8 event
uint32 entity_id
